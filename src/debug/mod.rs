//! Debug pictures.
