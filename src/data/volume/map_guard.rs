//! The guard of mapped volume files. A mapped file that shrinks while it is open (another
//! program truncates it, a network file system drops it) turns the next read of a page past
//! its new end into SIGBUS, which would end the process without a word. The guard handles
//! SIGBUS for the address ranges of the maps it knows: a fault inside one ends the process
//! with exit status 74 (EX_IOERR) and one line naming the file; a fault anywhere else meets
//! the action that was there before (the default, or the Rust runtime's). It costs nothing while no fault happens (no check on any read). The
//! handler only loads atomics, writes to stderr and exits, all async-signal-safe. Unix only;
//! elsewhere maps are unguarded.

use std::path::Path;
use std::sync::atomic::{AtomicPtr, AtomicUsize, Ordering};

/// The exit status after a guarded fault (EX_IOERR of sysexits.h).
pub const EXIT_STATUS: i32 = 74;

/// Maps guarded at once; a map past these is still read, unguarded.
const SLOTS: usize = 64;

/// One guarded range and its message (a leaked, never freed line while the slot holds it).
struct Slot {
    start: AtomicUsize,
    len: AtomicUsize,
    message: AtomicPtr<u8>,
    message_len: AtomicUsize,
}

#[allow(clippy::declare_interior_mutable_const)]
const EMPTY: Slot = Slot { start: AtomicUsize::new(0), len: AtomicUsize::new(0), message: AtomicPtr::new(std::ptr::null_mut()), message_len: AtomicUsize::new(0) };
static GUARDED: [Slot; SLOTS] = [EMPTY; SLOTS];

/// A guarded range; unguarded when dropped (before its map is unmapped).
pub(crate) struct Guard {
    slot: Option<usize>,
}

impl Drop for Guard {
    fn drop(&mut self) {
        if let Some(k) = self.slot {
            let slot = &GUARDED[k];
            slot.len.store(0, Ordering::SeqCst);
            let message = slot.message.swap(std::ptr::null_mut(), Ordering::SeqCst);
            let len = slot.message_len.load(Ordering::SeqCst);
            slot.start.store(0, Ordering::SeqCst);
            if !message.is_null() {
                // SAFETY: the pointer and length are those `guard` leaked from a boxed slice.
                drop(unsafe { Box::from_raw(std::ptr::slice_from_raw_parts_mut(message, len)) });
            }
        }
    }
}

/// Guards `bytes` (a map of `path`) against SIGBUS: a fault inside it ends the process with
/// one line naming the file.
pub(crate) fn guard(bytes: &[u8], path: &Path) -> Guard {
    #[cfg(unix)]
    install();
    let line = format!("error: the mapped volume file {} shrank while it was read (another program truncated or replaced it); nothing more can be read from it\n", path.display()).into_bytes().into_boxed_slice();
    let len = line.len();
    let message = Box::into_raw(line) as *mut u8;
    for (k, slot) in GUARDED.iter().enumerate() {
        if slot.start.compare_exchange(0, bytes.as_ptr() as usize, Ordering::SeqCst, Ordering::SeqCst).is_ok() {
            slot.message_len.store(len, Ordering::SeqCst);
            slot.message.store(message, Ordering::SeqCst);
            slot.len.store(bytes.len(), Ordering::SeqCst);
            return Guard { slot: Some(k) };
        }
    }
    // SAFETY: the message was leaked just above and is not stored anywhere.
    drop(unsafe { Box::from_raw(std::ptr::slice_from_raw_parts_mut(message, len)) });
    Guard { slot: None }
}

/// The SIGBUS action before the guard's (the Rust runtime's stack-overflow handler, say),
/// put back for a fault outside every guarded map.
#[cfg(unix)]
static PREVIOUS: std::sync::OnceLock<libc::sigaction> = std::sync::OnceLock::new();

/// Installs the handler once.
#[cfg(unix)]
fn install() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // SAFETY: a zeroed sigaction with the handler, SA_SIGINFO and an empty mask is valid;
        // the previous one is written into a zeroed one.
        unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_sigbus as *const () as usize;
            action.sa_flags = libc::SA_SIGINFO;
            libc::sigemptyset(&mut action.sa_mask);
            let mut previous: libc::sigaction = std::mem::zeroed();
            if libc::sigaction(libc::SIGBUS, std::ptr::null(), &mut previous) == 0 {
                let _ = PREVIOUS.set(previous);
            }
            libc::sigaction(libc::SIGBUS, &action, std::ptr::null_mut());
        }
    });
}

#[cfg(unix)]
extern "C" fn on_sigbus(_signal: libc::c_int, info: *mut libc::siginfo_t, _context: *mut libc::c_void) {
    // SAFETY: the kernel passes a valid siginfo for SA_SIGINFO handlers.
    let address = unsafe { (*info).si_addr() } as usize;
    for slot in &GUARDED {
        let (start, len) = (slot.start.load(Ordering::SeqCst), slot.len.load(Ordering::SeqCst));
        if start != 0 && address >= start && address - start < len {
            let message = slot.message.load(Ordering::SeqCst);
            let message_len = slot.message_len.load(Ordering::SeqCst);
            // SAFETY: write(2) and _exit(2) are async-signal-safe; the message lives while the
            // slot holds it.
            unsafe {
                if !message.is_null() {
                    libc::write(2, message as *const libc::c_void, message_len);
                }
                libc::_exit(EXIT_STATUS);
            }
        }
    }
    // Not a guarded map: the action before the guard's (the default where there was none),
    // which the fault meets again on return.
    // SAFETY: sigaction(2) is async-signal-safe; the previous action was valid when read.
    unsafe {
        match PREVIOUS.get() {
            Some(previous) => libc::sigaction(libc::SIGBUS, previous, std::ptr::null_mut()),
            None => {
                libc::signal(libc::SIGBUS, libc::SIG_DFL);
                0
            }
        };
    }
}
