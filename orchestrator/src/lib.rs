//! placeholder
pub mod algorithm;
pub mod mock;
pub mod observer;
pub mod results;
pub mod slave;
