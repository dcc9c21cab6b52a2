//! Thickness maps (not yet implemented).
#![no_std]
