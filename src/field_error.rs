//! A setting with a value out of range: the one error type that the typed
//! settings of every layer (physics, randomisation, ES, the hierarchy)
//! return from their checks. The train layer's `ConfigError` wraps it with
//! the config key.

/// `field` (as its layer spells it) holds a value out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct FieldError {
    pub field: &'static str,
    pub message: String,
}

impl FieldError {
    pub fn new(field: &'static str, message: impl Into<String>) -> FieldError {
        FieldError {
            field,
            message: message.into(),
        }
    }
}
