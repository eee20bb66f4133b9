//! The experiment's figures (work in progress).
