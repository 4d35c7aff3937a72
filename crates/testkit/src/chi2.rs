//! (owned by the BSDF work; to be written)
