//! The one error type of the core. The Python glue turns each variant into one exception
//! class of `sensormodels.errors`.

/// Everything the core can refuse. Each variant names the argument at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// An argument has a value outside its domain (a negative resolution, a NaN in a pose).
    #[error("{name}: {message}")]
    InvalidArgument {
        /// The argument's name, as the caller spells it.
        name: String,
        /// What was wrong and what was expected.
        message: String,
    },
    /// An array argument has the wrong length for the other arguments.
    #[error("{name}: expected {expected} values, got {got}")]
    Shape {
        /// The argument's name.
        name: String,
        /// How many values the other arguments call for.
        expected: usize,
        /// How many were given.
        got: usize,
    },
    /// The caller raised the call's interrupt flag (Ctrl-C; see [`crate::interrupt`]).
    #[error("interrupted")]
    Interrupted,
}

/// Result with the core's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An [`Error::InvalidArgument`] for `name`.
    pub fn invalid(name: &str, message: impl Into<String>) -> Self {
        Error::InvalidArgument {
            name: name.to_string(),
            message: message.into(),
        }
    }
}

/// Checks that `values` holds exactly `expected` entries.
pub fn check_len<T>(name: &str, values: &[T], expected: usize) -> Result<()> {
    if values.len() == expected {
        Ok(())
    } else {
        Err(Error::Shape {
            name: name.to_string(),
            expected,
            got: values.len(),
        })
    }
}

/// Checks that every value is finite; names the first offending index.
pub fn check_finite(name: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(Error::invalid(
            name,
            format!(
                "value {} at flat index {i} is not finite; expected finite numbers",
                values[i]
            ),
        )),
    }
}
