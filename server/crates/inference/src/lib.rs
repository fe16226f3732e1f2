//! duodance-inference (being written)
