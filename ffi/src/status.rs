//! Status codes and error messages.
//!
//! Every function of the C API returns a status (`DRCC_OK` or an error code); the controller
//! keeps the status and message of the most recent call made on it. The core's
//! [`InputError`] variants map one to one onto codes, and their message is the core's own
//! `Display` text; the boundary adds its own errors (null pointer, storage, length, state).

use core::fmt::{self, Write};

use drcc_core::InputError;

/// A status code: `DRCC_OK` (0) or one of the `DRCC_ERR_*` codes.
pub type DrccStatus = i32;

/// Success.
pub const DRCC_OK: DrccStatus = 0;
/// A pointer argument that must not be NULL was NULL (the message names it).
pub const DRCC_ERR_NULL_POINTER: DrccStatus = 1;
/// The storage given to an `*_init` function is smaller than the configuration's
/// `DRCC_*_STORAGE_SIZE`.
pub const DRCC_ERR_STORAGE_TOO_SMALL: DrccStatus = 2;
/// A pointer is not aligned for its type (storage: to `DRCC_*_STORAGE_ALIGN`).
pub const DRCC_ERR_MISALIGNED: DrccStatus = 3;
/// The controller pointer does not point to storage initialised by an `*_init` function (its
/// magic word or its end marker is wrong: never initialised, released, or overwritten).
pub const DRCC_ERR_NOT_INITIALIZED: DrccStatus = 4;
/// An array length does not match (for example `n_steps` is not the horizon).
pub const DRCC_ERR_WRONG_LENGTH: DrccStatus = 5;
/// No plan yet: no step has succeeded since initialisation, reset or a configuration change.
pub const DRCC_ERR_NO_PLAN: DrccStatus = 6;
/// The core's `InputError::NonFinite`: a NaN or infinite number in the named field.
pub const DRCC_ERR_NON_FINITE: DrccStatus = 10;
/// The core's `InputError::OutOfRange`: a magnitude above 1e6 in the named field.
pub const DRCC_ERR_OUT_OF_RANGE: DrccStatus = 11;
/// The core's `InputError::NotPositiveSemidefinite`: a forecast covariance is not PSD.
pub const DRCC_ERR_NOT_POSITIVE_SEMIDEFINITE: DrccStatus = 12;
/// The core's `InputError::NonFiniteForecast`: a NaN or infinity in a pedestrian's forecast.
pub const DRCC_ERR_NON_FINITE_FORECAST: DrccStatus = 13;
/// The core's `InputError::TooFewSamples`: fewer than two samples for a covariance.
pub const DRCC_ERR_TOO_FEW_SAMPLES: DrccStatus = 14;
/// The core's `InputError::CapacityExceeded`: too many pedestrians (or samples per step).
pub const DRCC_ERR_CAPACITY_EXCEEDED: DrccStatus = 15;
/// The core's `InputError::InvalidConfig`: a configuration field out of range (named).
pub const DRCC_ERR_INVALID_CONFIG: DrccStatus = 16;

/// The static name of every status code, in one place (`drcc_status_str`).
pub(crate) fn name(status: DrccStatus) -> &'static core::ffi::CStr {
    match status {
        DRCC_OK => c"DRCC_OK",
        DRCC_ERR_NULL_POINTER => c"DRCC_ERR_NULL_POINTER",
        DRCC_ERR_STORAGE_TOO_SMALL => c"DRCC_ERR_STORAGE_TOO_SMALL",
        DRCC_ERR_MISALIGNED => c"DRCC_ERR_MISALIGNED",
        DRCC_ERR_NOT_INITIALIZED => c"DRCC_ERR_NOT_INITIALIZED",
        DRCC_ERR_WRONG_LENGTH => c"DRCC_ERR_WRONG_LENGTH",
        DRCC_ERR_NO_PLAN => c"DRCC_ERR_NO_PLAN",
        DRCC_ERR_NON_FINITE => c"DRCC_ERR_NON_FINITE",
        DRCC_ERR_OUT_OF_RANGE => c"DRCC_ERR_OUT_OF_RANGE",
        DRCC_ERR_NOT_POSITIVE_SEMIDEFINITE => c"DRCC_ERR_NOT_POSITIVE_SEMIDEFINITE",
        DRCC_ERR_NON_FINITE_FORECAST => c"DRCC_ERR_NON_FINITE_FORECAST",
        DRCC_ERR_TOO_FEW_SAMPLES => c"DRCC_ERR_TOO_FEW_SAMPLES",
        DRCC_ERR_CAPACITY_EXCEEDED => c"DRCC_ERR_CAPACITY_EXCEEDED",
        DRCC_ERR_INVALID_CONFIG => c"DRCC_ERR_INVALID_CONFIG",
        _ => c"DRCC_UNKNOWN_STATUS",
    }
}

/// Why a call failed: the core's [`InputError`], or an error of the boundary itself.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Error {
    /// A NULL pointer for the named argument.
    Null(&'static str),
    /// Storage of `given` bytes where `needed` are needed.
    StorageTooSmall {
        /// Bytes given.
        given: usize,
        /// Bytes needed.
        needed: usize,
    },
    /// The named pointer is not aligned to `align` bytes.
    Misaligned {
        /// Which argument.
        field: &'static str,
        /// The alignment it needs.
        align: usize,
    },
    /// The controller's magic word or end marker is wrong.
    NotInitialized,
    /// The named length is `given`, `expected` was required.
    WrongLength {
        /// Which argument.
        field: &'static str,
        /// The length required.
        expected: usize,
        /// The length given.
        given: usize,
    },
    /// No step has produced a plan yet.
    NoPlan,
    /// The core rejected an input.
    Input(InputError),
}

impl From<InputError> for Error {
    fn from(e: InputError) -> Self {
        Self::Input(e)
    }
}

impl Error {
    /// The status code of this error.
    pub fn status(&self) -> DrccStatus {
        match self {
            Self::Null(_) => DRCC_ERR_NULL_POINTER,
            Self::StorageTooSmall { .. } => DRCC_ERR_STORAGE_TOO_SMALL,
            Self::Misaligned { .. } => DRCC_ERR_MISALIGNED,
            Self::NotInitialized => DRCC_ERR_NOT_INITIALIZED,
            Self::WrongLength { .. } => DRCC_ERR_WRONG_LENGTH,
            Self::NoPlan => DRCC_ERR_NO_PLAN,
            Self::Input(e) => match e {
                InputError::NonFinite { .. } => DRCC_ERR_NON_FINITE,
                InputError::OutOfRange { .. } => DRCC_ERR_OUT_OF_RANGE,
                InputError::NotPositiveSemidefinite { .. } => DRCC_ERR_NOT_POSITIVE_SEMIDEFINITE,
                InputError::NonFiniteForecast { .. } => DRCC_ERR_NON_FINITE_FORECAST,
                InputError::TooFewSamples { .. } => DRCC_ERR_TOO_FEW_SAMPLES,
                InputError::CapacityExceeded { .. } => DRCC_ERR_CAPACITY_EXCEEDED,
                InputError::InvalidConfig { .. } => DRCC_ERR_INVALID_CONFIG,
            },
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Null(field) => write!(f, "{field}: null pointer"),
            Self::StorageTooSmall { given, needed } => {
                write!(f, "storage: {given} bytes given, {needed} needed")
            }
            Self::Misaligned { field, align } => {
                write!(f, "{field}: not aligned to {align} bytes")
            }
            Self::NotInitialized => write!(
                f,
                "ctrl: not an initialised controller (bad magic word or end marker)"
            ),
            Self::WrongLength {
                field,
                expected,
                given,
            } => write!(f, "{field}: length {given} given, {expected} required"),
            Self::NoPlan => write!(f, "plan: no step has produced a plan yet"),
            Self::Input(e) => write!(f, "{e}"),
        }
    }
}

/// Longest message (bytes, without the NUL) that `drcc_last_error_message` returns: a buffer of
/// `DRCC_MESSAGE_CAPACITY + 1` bytes always holds the whole message (the longest is about 100).
pub const DRCC_MESSAGE_CAPACITY: usize = 128;

/// A message in fixed storage: `len ≤ DRCC_MESSAGE_CAPACITY` bytes of UTF-8 (cut at a character
/// boundary if it had to be shortened).
#[derive(Clone, Copy, Debug)]
#[repr(C)]
pub(crate) struct Message {
    len: u32,
    bytes: [u8; DRCC_MESSAGE_CAPACITY],
}

impl Message {
    pub(crate) const EMPTY: Self = Self {
        len: 0,
        bytes: [0; DRCC_MESSAGE_CAPACITY],
    };

    /// The message of `e`.
    pub(crate) fn of(e: &Error) -> Self {
        let mut m = Self::EMPTY;
        // A full buffer only cuts the message: the write's error is the cut.
        let _ = write!(m, "{e}");
        m
    }

    /// The stored bytes (a corrupted length is clamped to the capacity).
    pub(crate) fn as_bytes(&self) -> &[u8] {
        let n = (self.len as usize).min(DRCC_MESSAGE_CAPACITY);
        self.bytes.get(..n).unwrap_or(&[])
    }
}

impl Write for Message {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        let start = (self.len as usize).min(DRCC_MESSAGE_CAPACITY);
        let room = DRCC_MESSAGE_CAPACITY - start;
        let mut n = s.len().min(room);
        while !s.is_char_boundary(n) {
            n -= 1;
        }
        if let (Some(dst), Some(src)) = (self.bytes.get_mut(start..start + n), s.get(..n)) {
            dst.copy_from_slice(src.as_bytes());
        }
        self.len = (start + n) as u32;
        if n < s.len() { Err(fmt::Error) } else { Ok(()) }
    }
}

/// Copies `msg` into `buf` (capacity `cap`) as a NUL-terminated string, cut to `cap − 1` bytes;
/// returns `msg.len()`, the length needed (without the NUL).
pub(crate) fn copy_c_string(msg: &[u8], buf: Option<&mut [u8]>) -> usize {
    if let Some(buf) = buf {
        let n = msg.len().min(buf.len().saturating_sub(1));
        if let (Some(dst), Some(src)) = (buf.get_mut(..n), msg.get(..n)) {
            dst.copy_from_slice(src);
        }
        if let Some(nul) = buf.get_mut(n) {
            *nul = 0;
        }
    }
    msg.len()
}
