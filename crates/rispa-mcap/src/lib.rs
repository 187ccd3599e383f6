//! The rispa trajectory file format (being written).
