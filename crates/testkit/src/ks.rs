//! (owned by the culling work; to be written)
