//! Biology: layers, living and necrotic cells, proliferation, growth and active edge tensions.
