//! duodance-export (being written)
