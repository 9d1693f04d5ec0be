//! Synthetic MLS street.
