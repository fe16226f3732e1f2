//! duodance-motion (being written)
