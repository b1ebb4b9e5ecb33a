//! No code: this crate only names the features of a few third-party dependencies (see its
//! manifest, and `tests/tests/release_features.rs`, which checks it).
