//! safespec facade
