//! Work in progress: the Frenet planner, PTG and JMT example, to be merged into `crates/trajectory`.
