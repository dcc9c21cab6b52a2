//! Kubelka-Munk optics (work in progress).
#![no_std]
