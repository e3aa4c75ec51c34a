//! Zero-filled arrays that are about to be accumulated into (`a[k] += …`).
//!
//! `vec![0.0; n]` asks the allocator for zeroed memory, which for large arrays is fresh pages
//! the kernel maps lazily: the first *read* of a page maps the shared zero page, and the
//! following *write* then faults again to copy it (copy-on-write), flushing the page from the
//! TLB of every core the process runs on — an inter-processor interrupt, which in a virtual
//! machine is a trap to the hypervisor. An accumulation reads each element before writing it,
//! so every page of a `vec![0.0; n]` it fills paid two faults and a cross-core flush: on the
//! 2-core VM this project is measured on, that was most of the system time of a refined
//! convolution (half a second on the mixed chain), and a profile showed it as `do_wp_page` →
//! `flush_tlb_mm_range` → `x2apic_send_IPI`.
//!
//! [`written_zeros`] writes the zeros instead, so each page faults once, on a write, and is
//! never remapped. Arrays that are only written (or only read) need no such care.

/// `n` copies of `zero` (the additive identity), written element by element so that every page
/// is faulted in by a write (module docs).
///
/// ```
/// let v = wsdensity::zeroed::written_zeros(5, 0.0f64);
/// assert_eq!(v, vec![0.0; 5]);
/// ```
pub fn written_zeros<T: Copy>(n: usize, zero: T) -> Vec<T> {
    let mut v = Vec::with_capacity(n);
    // Hidden from the optimiser: an allocation followed by a fill it knows to be zero may be
    // turned back into a zeroed allocation, which is what this function exists to avoid.
    v.resize(n, std::hint::black_box(zero));
    v
}
