//! Helpers shared by bslc-scene's test binaries (and, by path, the fuzz targets).

pub mod accessors;
