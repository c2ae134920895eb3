//! Energy terms and forces.
