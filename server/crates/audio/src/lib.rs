//! duodance-audio (being written)
