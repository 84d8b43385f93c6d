//! Reading what C passes: pointers checked (NULL, alignment), arrays of the handle's joint
//! count, values finite. Every failure names the argument (and the joint) in the last error.

use std::ffi::{c_char, CStr};

use crate::error::fail;
use crate::Status;

/// A required pointer to a `T`: not NULL and aligned.
pub(crate) fn pointer<T>(p: *const T, name: &str) -> Result<*const T, Status> {
    if p.is_null() {
        return Err(fail(
            Status::TddobErrorPointer,
            format_args!("{name}: NULL"),
        ));
    }
    if !p.is_aligned() {
        return Err(fail(
            Status::TddobErrorPointer,
            format_args!("{name}: not aligned for its type"),
        ));
    }
    Ok(p)
}

/// `joints` must be the handle's joint count `expected`.
pub(crate) fn joint_count(joints: usize, expected: usize) -> Result<(), Status> {
    if joints == expected {
        Ok(())
    } else {
        Err(fail(
            Status::TddobErrorLength,
            format_args!("joints: {joints} given, the handle has {expected}"),
        ))
    }
}

/// The `n` values at `p` (not NULL), each finite.
///
/// # Safety
/// `p`, when not NULL, points at `n` readable `f64`s.
pub(crate) unsafe fn finite<'a>(p: *const f64, n: usize, name: &str) -> Result<&'a [f64], Status> {
    let p = pointer(p, name)?;
    // SAFETY: not NULL and aligned (checked); `n` readable values (the caller's contract).
    let values = unsafe { std::slice::from_raw_parts(p, n) };
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(values),
        Some(i) => Err(fail(
            Status::TddobErrorNotFinite,
            format_args!("{name}[{i}]: must be finite, got {}", values[i]),
        )),
    }
}

/// As [`finite`], `None` for a NULL pointer.
///
/// # Safety
/// As [`finite`].
pub(crate) unsafe fn optional<'a>(
    p: *const f64,
    n: usize,
    name: &str,
) -> Result<Option<&'a [f64]>, Status> {
    if p.is_null() {
        Ok(None)
    } else {
        // SAFETY: the caller's contract.
        unsafe { finite(p, n, name) }.map(Some)
    }
}

/// The `n` values at `p` (not NULL), of any value (parameters, checked by the law).
///
/// # Safety
/// As [`finite`].
pub(crate) unsafe fn values<'a, T>(p: *const T, n: usize, name: &str) -> Result<&'a [T], Status> {
    let p = pointer(p, name)?;
    // SAFETY: not NULL and aligned (checked); `n` readable values (the caller's contract).
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

/// A NUL-terminated UTF-8 string (not NULL).
///
/// # Safety
/// `p`, when not NULL, points at a NUL-terminated string.
pub(crate) unsafe fn text<'a>(p: *const c_char, name: &str) -> Result<&'a str, Status> {
    let p = pointer(p, name)?;
    // SAFETY: not NULL; NUL-terminated (the caller's contract).
    unsafe { CStr::from_ptr(p) }.to_str().map_err(|_| {
        fail(
            Status::TddobErrorParameter,
            format_args!("{name}: not UTF-8"),
        )
    })
}

/// `values` into the `values.len()` doubles at `out` (checked not NULL and aligned before any
/// work by the caller).
///
/// # Safety
/// `out` points at `values.len()` writable `f64`s.
pub(crate) unsafe fn write(out: *mut f64, values: impl ExactSizeIterator<Item = f64>) {
    for (i, v) in values.enumerate() {
        // SAFETY: the caller's contract; element writes, so `out` may alias an input.
        unsafe { out.add(i).write(v) };
    }
}

/// A handle passed to a call: not NULL, aligned.
///
/// # Safety
/// `p`, when not NULL, is a live handle of this type from its constructor, used by one
/// thread at a time.
pub(crate) unsafe fn handle<'a, T>(p: *mut T, name: &str) -> Result<&'a mut T, Status> {
    let p = pointer(p.cast_const(), name)?.cast_mut();
    // SAFETY: the caller's contract.
    Ok(unsafe { &mut *p })
}

/// Writes a new handle into `*out` (checked before any work).
///
/// # Safety
/// `out` is a writable, aligned pointer.
pub(crate) unsafe fn publish<T>(out: *mut *mut T, value: T) {
    // SAFETY: the caller's contract.
    unsafe { out.write(Box::into_raw(Box::new(value))) };
}
