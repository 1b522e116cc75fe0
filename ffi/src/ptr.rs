//! The only place that turns C pointers into Rust references. Every function here checks what
//! can be checked (NULL, alignment, the controller's magic word and end marker, length
//! overflow) and relies on the C caller for what cannot (that a non-NULL pointer points to that
//! many readable / writable bytes, which no other thread touches during the call).

use core::ffi::c_void;
use core::mem::{align_of, offset_of, size_of};

use drcc_core::Predictions;
use drcc_core::rng::Xoshiro128PlusPlus;
use rand_core::SeedableRng;

use crate::status::{Error, Message};
use crate::{
    Api, ControllerConfig, DRCC_OK, DrccController, END_MARKER, Header, KIND_NONE, KIND_PAPER,
    KIND_SMALL, MAGIC, PaperSlot, STORAGE_ALIGN, Slot, SmallSlot,
};

/// `p` as a shared reference: NULL and misalignment are errors naming `field`.
///
/// # Safety
/// A non-NULL, aligned `p` must point to a valid `T` that stays unchanged during the call.
pub(crate) unsafe fn reference<'a, T>(p: *const T, field: &'static str) -> Result<&'a T, Error> {
    check(p, field)?;
    // SAFETY: non-NULL and aligned (checked); valid by the caller's contract.
    Ok(unsafe { &*p })
}

/// `p` as an exclusive reference: NULL and misalignment are errors naming `field`.
///
/// # Safety
/// A non-NULL, aligned `p` must point to a valid `T` that nothing else accesses during the call.
pub(crate) unsafe fn reference_mut<'a, T>(
    p: *mut T,
    field: &'static str,
) -> Result<&'a mut T, Error> {
    check(p, field)?;
    // SAFETY: non-NULL and aligned (checked); exclusive and valid by the caller's contract.
    Ok(unsafe { &mut *p })
}

/// `len` elements at `p` as a slice: NULL, misalignment and a byte length above `isize::MAX`
/// are errors naming `field`.
///
/// # Safety
/// A non-NULL, aligned `p` must point to `len` valid `T`s that stay unchanged during the call.
pub(crate) unsafe fn slice<'a, T>(
    p: *const T,
    len: usize,
    field: &'static str,
) -> Result<&'a [T], Error> {
    check(p, field)?;
    check_len::<T>(len, field)?;
    // SAFETY: non-NULL, aligned, byte length ≤ isize::MAX (checked); valid by the contract.
    Ok(unsafe { core::slice::from_raw_parts(p, len) })
}

/// `len` elements at `p` as an exclusive slice (see [`slice`]).
///
/// # Safety
/// A non-NULL, aligned `p` must point to `len` writable `T`s that nothing else accesses during
/// the call.
pub(crate) unsafe fn slice_mut<'a, T>(
    p: *mut T,
    len: usize,
    field: &'static str,
) -> Result<&'a mut [T], Error> {
    check(p, field)?;
    check_len::<T>(len, field)?;
    // SAFETY: non-NULL, aligned, byte length ≤ isize::MAX (checked); exclusive by the contract.
    Ok(unsafe { core::slice::from_raw_parts_mut(p, len) })
}

fn check<T>(p: *const T, field: &'static str) -> Result<(), Error> {
    if p.is_null() {
        Err(Error::Null(field))
    } else if (p as usize) % align_of::<T>() != 0 {
        Err(Error::Misaligned {
            field,
            align: align_of::<T>(),
        })
    } else {
        Ok(())
    }
}

fn check_len<T>(len: usize, field: &'static str) -> Result<(), Error> {
    match len.checked_mul(size_of::<T>()) {
        Some(bytes) if bytes <= isize::MAX as usize => Ok(()),
        _ => Err(Error::WrongLength {
            field,
            expected: isize::MAX as usize / size_of::<T>().max(1),
            given: len,
        }),
    }
}

/// Checks `storage` and `size` for a slot of `needed` bytes.
fn check_storage(storage: *mut c_void, size: usize, needed: usize) -> Result<(), Error> {
    if storage.is_null() {
        Err(Error::Null("storage"))
    } else if (storage as usize) % STORAGE_ALIGN != 0 {
        Err(Error::Misaligned {
            field: "storage",
            align: STORAGE_ALIGN,
        })
    } else if size < needed {
        Err(Error::StorageTooSmall {
            given: size,
            needed,
        })
    } else {
        Ok(())
    }
}

/// Builds a controller of configuration `config` in `storage` (`size` bytes, of which the
/// configuration needs `needed`), with kind word `kind`.
///
/// On an invalid configuration the storage holds only a header (kind "none") with the error's
/// status and message, so that `drcc_last_error_message` can name the field, and every other
/// function reports `DRCC_ERR_NOT_INITIALIZED`. On an error of `storage` or `size` nothing is
/// written.
///
/// Not inlined: `Controller::new` returns its value through a stack temporary of about the
/// controller's size, which lives in this frame only (as in the firmware's `init_controller`).
///
/// # Safety
/// A non-NULL, aligned `storage` must point to `size` writable bytes that nothing else accesses
/// during the call.
#[inline(never)]
pub(crate) unsafe fn init<'a, const K: usize, const N: usize, const E: usize, const P: usize>(
    storage: *mut c_void,
    size: usize,
    needed: usize,
    kind: u32,
    config: Result<ControllerConfig, Error>,
) -> Result<&'a mut Slot<K, N, E, P>, Error> {
    check_storage(storage, size, needed)?;
    debug_assert!(size_of::<Slot<K, N, E, P>>() <= needed);
    let p = storage.cast::<Slot<K, N, E, P>>();
    let header = |status, message| Header {
        magic: MAGIC,
        kind: KIND_NONE,
        status,
        message,
    };
    let controller = config.and_then(|c| drcc_core::Controller::new(c).map_err(Error::from));
    match controller {
        Err(e) => {
            // SAFETY: `storage` is non-NULL, aligned for the slot (STORAGE_ALIGN ≥ its
            // alignment) and has at least `size_of::<Slot>()` writable bytes (checked); the
            // header is the slot's first field.
            unsafe { (&raw mut (*p).header).write(header(e.status(), Message::of(&e))) };
            Err(e)
        }
        Ok(controller) => {
            // SAFETY: as above; each field is written once, before any reference to the slot is
            // formed, and the kind word that makes it valid last.
            unsafe {
                (&raw mut (*p).header).write(header(DRCC_OK, Message::EMPTY));
                (&raw mut (*p).rng).write(Xoshiro128PlusPlus::seed_from_u64(0));
                (&raw mut (*p).controller).write(controller);
                (&raw mut (*p).predictions).write(Predictions::new());
                (&raw mut (*p).end).write(END_MARKER);
                (&raw mut (*p).header.kind).write(kind);
                Ok(&mut *p)
            }
        }
    }
}

/// Reads the magic and kind words of `ctrl`.
///
/// # Safety
/// A non-NULL, aligned `ctrl` must point to at least a [`Header`]'s readable bytes.
unsafe fn words(ctrl: *mut DrccController) -> Result<(*mut u8, u32), Error> {
    if ctrl.is_null() {
        return Err(Error::Null("ctrl"));
    }
    if (ctrl as usize) % STORAGE_ALIGN != 0 {
        return Err(Error::Misaligned {
            field: "ctrl",
            align: STORAGE_ALIGN,
        });
    }
    let base = ctrl.cast::<u8>();
    // SAFETY: aligned to STORAGE_ALIGN (≥ 8) and readable by the contract; every bit pattern is
    // a valid u64 / u32.
    let (magic, kind) = unsafe {
        (
            base.add(offset_of!(Header, magic)).cast::<u64>().read(),
            base.add(offset_of!(Header, kind)).cast::<u32>().read(),
        )
    };
    if magic != MAGIC {
        return Err(Error::NotInitialized);
    }
    Ok((base, kind))
}

/// The header of an initialised storage, also of one whose initialisation failed on its
/// configuration (for its message).
///
/// # Safety
/// A non-NULL, aligned `ctrl` must point to at least a [`Header`]'s readable bytes, and be
/// storage that only the API writes to (as after an `*_init` function).
pub(crate) unsafe fn header<'a>(ctrl: *mut DrccController) -> Result<&'a Header, Error> {
    // SAFETY: forwarded contract.
    let (base, _) = unsafe { words(ctrl) }?;
    // SAFETY: the magic word is the API's, so the header was written by `init`; every field of
    // Header is valid for every bit pattern except none (integers and bytes).
    Ok(unsafe { &*base.cast::<Header>() })
}

/// The controller behind `ctrl`, checked: NULL, alignment, magic word, kind word and end
/// marker.
///
/// # Safety
/// A non-NULL, aligned `ctrl` must point to readable storage of at least a [`Header`]; if its
/// magic and kind words are the API's it must be a slot built by [`init`] that only the API
/// writes to and nothing else accesses during the call.
pub(crate) unsafe fn controller<'a>(ctrl: *mut DrccController) -> Result<&'a mut dyn Api, Error> {
    // SAFETY: forwarded contract.
    let (base, kind) = unsafe { words(ctrl) }?;
    let end_ok = |offset: usize| {
        // SAFETY: the kind word says the storage holds that slot, so `offset` (its `end` field,
        // 8-aligned) is within it.
        unsafe { base.add(offset).cast::<u64>().read() == END_MARKER }
    };
    match kind {
        KIND_PAPER if end_ok(offset_of!(PaperSlot, end)) => {
            // SAFETY: a slot built by `init` (magic, kind and end marker are the API's),
            // exclusive by the contract.
            Ok(unsafe { &mut *base.cast::<PaperSlot>() })
        }
        KIND_SMALL if end_ok(offset_of!(SmallSlot, end)) => {
            // SAFETY: as above.
            Ok(unsafe { &mut *base.cast::<SmallSlot>() })
        }
        _ => Err(Error::NotInitialized),
    }
}

/// Clears the magic word of an initialised storage (`drcc_release`).
///
/// # Safety
/// As [`controller`].
pub(crate) unsafe fn release(ctrl: *mut DrccController) -> Result<(), Error> {
    // SAFETY: forwarded contract.
    let (base, _) = unsafe { words(ctrl) }?;
    // SAFETY: aligned and writable storage holding a header (its magic word is the API's).
    unsafe { base.add(offset_of!(Header, magic)).cast::<u64>().write(0) };
    Ok(())
}
