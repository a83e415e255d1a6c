//! Slave runtime. Work in progress.
