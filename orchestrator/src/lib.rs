//! placeholder
pub mod algorithm;
pub mod cli;
pub mod fmu_slave;
pub mod metrics;
pub mod mock;
pub mod observer;
pub mod plots;
pub mod results;
pub mod slave;
pub mod ssp;
pub mod system;
