//! Reference renderer (not yet implemented).
