//! Hardware: valve, sensor and rig traits (arrives with its own issue).
