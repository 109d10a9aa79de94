#![cfg_attr(not(feature = "std"), no_std)]
//! Placeholder: filled in by its issue.
