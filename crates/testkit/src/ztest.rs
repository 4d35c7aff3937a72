//! Per-pixel Z-tests against reference images (to be written).
