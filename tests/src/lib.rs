//! End-to-end tests of the `gaitlab` binary live in `tests/`; this library is empty on purpose.
