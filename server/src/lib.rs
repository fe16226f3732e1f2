//! DuoDance server library (being written).
