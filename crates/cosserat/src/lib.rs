//! Cosserat-rod model of smarod's tendon-driven continuum robot (no_std, no alloc).
#![no_std]
