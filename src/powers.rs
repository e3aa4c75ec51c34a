//! Binary powers (repeated squaring), shared by histogram powers
//! ([`crate::convolution::power`]), series powers ([`crate::hermite::power`]) and the Hermite
//! pipeline ([`crate::hermite::power_reduced`]).
//!
//! A chain of `b` identical segments has the density `ρ^{*b}`. Squaring the running power
//! (`ρ, ρ², ρ⁴, …`) and multiplying it into the result for every set bit of `b` needs
//! [`power_steps`]`(b) ≤ 2·⌊log2 b⌋` products instead of `b − 1`. Convolution powers of one
//! density commute, so the order in which the squares are multiplied in does not matter
//! mathematically; this routine always multiplies `result * square` (result on the base side).

use std::borrow::Cow;

/// `x^b` under the product `mul` by binary powers: calls `mul(result, square)` for every set
/// bit of `b` after the lowest and `mul(square, square)` for every bit below the highest,
/// [`power_steps`]`(b)` calls in all. Stops at the first error `mul` returns.
///
/// ```
/// use wsdensity::powers::{binary_power, power_steps};
/// let mut calls = 0;
/// let r = binary_power(&3u64, 13, |a, b| -> Result<u64, ()> {
///     calls += 1;
///     Ok(a * b)
/// });
/// assert_eq!(r, Ok(3u64.pow(13)));
/// assert_eq!(calls, power_steps(13)); // 3 squarings + 2 multiplications
/// ```
///
/// # Errors
/// The first error of `mul`.
///
/// # Panics
/// When `b == 0` (the identity of a convolution, a delta, is not a density of the same kind):
/// callers check it and return their own error.
pub fn binary_power<T: Clone, E>(x: &T, b: u64, mul: impl FnMut(&T, &T) -> Result<T, E>) -> Result<T, E> {
    binary_power_cow(x, b, mul).map(Cow::into_owned)
}

/// [`binary_power`] without copies: the same products in the same order, but `x` is borrowed
/// (returned borrowed when `b` is 1) and the last square is moved into the result when it is
/// the result (a power of two), so a histogram of 10^7 bins is not duplicated for nothing.
///
/// ```
/// use std::borrow::Cow;
/// use wsdensity::powers::{binary_power, binary_power_cow};
/// let mul = |a: &u64, b: &u64| -> Result<u64, ()> { Ok(a * b) };
/// for b in 1..20 {
///     assert_eq!(binary_power_cow(&3u64, b, mul).map(Cow::into_owned), binary_power(&3u64, b, mul));
/// }
/// assert!(matches!(binary_power_cow(&3u64, 1, mul), Ok(Cow::Borrowed(_))));
/// ```
///
/// # Errors
/// The first error of `mul`.
///
/// # Panics
/// When `b == 0`, as [`binary_power`].
pub fn binary_power_cow<T: Clone, E>(
    x: &T,
    b: u64,
    mut mul: impl FnMut(&T, &T) -> Result<T, E>,
) -> Result<Cow<'_, T>, E> {
    assert!(b >= 1, "expected a power of at least 1, got 0");
    let mut square = Cow::Borrowed(x);
    let mut result: Option<Cow<'_, T>> = None;
    let mut e = b;
    loop {
        let bit = e & 1 == 1;
        e >>= 1;
        if bit {
            result = Some(match result {
                // The highest bit: the square itself is the result.
                None if e == 0 => return Ok(square),
                None => square.clone(),
                Some(r) => Cow::Owned(mul(&r, &square)?),
            });
        }
        if e == 0 {
            break;
        }
        square = Cow::Owned(mul(&square, &square)?);
    }
    Ok(result.expect("b >= 1 has a set bit"))
}

/// The number of products [`binary_power`] performs for the power `b`: `⌊log2 b⌋` squarings
/// plus one product less than the number of set bits (0 for `b ≤ 1`).
///
/// ```
/// use wsdensity::powers::power_steps;
/// assert_eq!([1, 2, 3, 4, 5, 8, 1024].map(power_steps), [0, 1, 2, 2, 3, 3, 10]);
/// ```
pub fn power_steps(b: usize) -> usize {
    if b <= 1 { 0 } else { (usize::BITS - 1 - b.leading_zeros()) as usize + b.count_ones() as usize - 1 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_and_results_match_the_schedule() {
        for b in 1..=70u64 {
            let mut calls = 0;
            let r = binary_power(&1u64, b, |x, y| -> Result<u64, ()> {
                calls += 1;
                Ok(x + y)
            })
            .unwrap();
            assert_eq!(r, b);
            assert_eq!(calls, power_steps(b as usize), "b = {b}");
            let bound = 2 * (u64::BITS - 1 - b.leading_zeros()) as usize;
            assert!(calls <= bound, "b = {b}: {calls} calls > {bound}");
        }
    }

    #[test]
    fn the_first_error_stops_the_schedule() {
        let mut calls = 0;
        let r = binary_power(&1u64, 7, |_, _| -> Result<u64, &str> {
            calls += 1;
            Err("no")
        });
        assert_eq!((r, calls), (Err("no"), 1));
    }
}
