//! Where an FMU binary keeps its [`ModelMeta`]: built on first use, shared by every instance,
//! and freed when the binary is unloaded.
//!
//! A `static OnceLock` would never be dropped: each `dlopen`/`dlclose` of the binary left its
//! variable table, dispatch tables, description, XML and HTML on the heap (26 KB for the plant,
//! 76 KB for the controller), so a host that reloads FMUs grew without bound. The cell counts
//! live instances, and [`export_fmu!`](crate::export_fmu) registers [`MetaCell::release`] as
//! an ELF destructor (`.fini_array`), which the dynamic loader runs when it unloads the binary
//! (and at process exit). The metadata is freed only if no instance is alive then: an
//! instance a host never freed keeps its metadata (leaked with it) rather than dangle.

use super::Model;
use super::describe::ModelMeta;
use std::sync::atomic::{AtomicPtr, AtomicUsize, Ordering};

/// The metadata of one model, shared by its instances (see the module documentation).
pub struct MetaCell<M> {
    meta: AtomicPtr<ModelMeta<M>>,
    live_instances: AtomicUsize,
}

impl<M: Model> MetaCell<M> {
    /// An empty cell (for a `static`).
    #[allow(clippy::new_without_default)]
    pub const fn new() -> Self {
        MetaCell {
            meta: AtomicPtr::new(std::ptr::null_mut()),
            live_instances: AtomicUsize::new(0),
        }
    }

    /// The metadata, built on first use. Valid until [`release`](Self::release), which the
    /// binary's unloading runs: as long as code of this binary can run, in practice.
    pub fn get(&'static self) -> &'static ModelMeta<M> {
        let p = self.meta.load(Ordering::Acquire);
        if !p.is_null() {
            // SAFETY: a non-null pointer is a leaked `Box` that only `release` frees.
            return unsafe { &*p };
        }
        self.build()
    }

    #[cold]
    fn build(&'static self) -> &'static ModelMeta<M> {
        let fresh = Box::into_raw(Box::new(ModelMeta::<M>::build()));
        match self.meta.compare_exchange(
            std::ptr::null_mut(),
            fresh,
            Ordering::AcqRel,
            Ordering::Acquire,
        ) {
            // SAFETY: just published; freed only by `release`.
            Ok(_) => unsafe { &*fresh },
            Err(existing) => {
                // Another thread built it first: keep theirs.
                // SAFETY: `fresh` was never shared.
                drop(unsafe { Box::from_raw(fresh) });
                // SAFETY: as in `get`.
                unsafe { &*existing }
            }
        }
    }

    /// An instance was created.
    pub fn instance_created(&self) {
        self.live_instances.fetch_add(1, Ordering::AcqRel);
    }

    /// An instance was freed.
    pub fn instance_freed(&self) {
        self.live_instances.fetch_sub(1, Ordering::AcqRel);
    }

    /// Instances alive now.
    pub fn live_instances(&self) -> usize {
        self.live_instances.load(Ordering::Acquire)
    }

    /// Free the metadata if no instance is alive (else leave it: they point to it).
    ///
    /// # Safety
    /// No reference obtained from [`get`](Self::get) may be used afterwards: call it only when
    /// the binary is being unloaded (or the process exits), when no code of it runs any more.
    pub unsafe fn release(&self) {
        if self.live_instances() != 0 {
            return;
        }
        let p = self.meta.swap(std::ptr::null_mut(), Ordering::AcqRel);
        if !p.is_null() {
            // SAFETY: a leaked `Box` from `build`, taken out of the cell exactly once.
            drop(unsafe { Box::from_raw(p) });
        }
    }
}
