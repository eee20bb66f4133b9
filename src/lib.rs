//! End-to-end tests of the simulator live in `tests/`; this library is empty.
