//! Shape measures of a spheroid (reduced volume, cross-sections, side numbers) and pictures.
