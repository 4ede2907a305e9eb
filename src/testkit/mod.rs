//! Generated scenes and rays for tests, benchmarks and the comparison tools: geometry
//! ([`scenes`]) and the hard ray cases with the hit-by-hit comparison of backends
//! ([`conformance`]). Nothing here renders; `accel/` holds only accelerators.

pub mod conformance;
pub mod ladder;
pub mod scenes;
