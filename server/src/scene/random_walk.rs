//! Random walks over the house (placeholder while building).
