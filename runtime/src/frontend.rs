//! Streaming log-mel front end (placeholder: being written).
