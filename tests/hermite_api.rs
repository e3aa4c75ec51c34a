//! End-to-end use of the public Hermite API on the paper's truss (2-module halves, fast).

use wsdensity::grid::{Grid, Spacing};
use wsdensity::hermite::{Scale, Series, Sizes, chain, convolve, power, read_series, write_series};
use wsdensity::manipulator::Chain;

mod common;

use common::build::paper_truss;

#[test]
fn fit_square_evaluate_and_store() {
    let two = Chain::repeat(paper_truss(4), 2);
    let frames = two.frames();
    assert_eq!(frames.len(), 4096);
    let s = Series::fit_frames(&frames, Sizes::cube(8), Scale::Auto).unwrap();
    let sq = convolve(&s, &s);
    assert_eq!(sq.sizes(), Sizes::new(22, 22, 8));
    let m = s.mass();
    assert!(((sq.mass() - m * m) / (m * m)).abs() < 1e-12);
    // power(2) and chain([s, s]) are the same product.
    let p = power(&s, 2, None).unwrap();
    let c = chain(&[s.clone(), s.clone()], None).unwrap();
    assert_eq!(p, sq);
    assert_eq!(c, sq);
    // Bin averages on a grid covering the 4-module workspace carry (nearly) all the mass.
    let four = Chain::repeat(paper_truss(4), 4);
    let grid = Grid::covering(Spacing::default(), &four.position_bounds(), 30).unwrap();
    let h = sq.bin_averages(&grid);
    assert!(((h.mass() - sq.mass()) / sq.mass()).abs() < 1e-6, "{} vs {}", h.mass(), sq.mass());
    // Truncation back to the paper's size, and a file round trip.
    let cut = sq.truncate(Sizes::cube(8));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sq.json");
    write_series(&path, &cut, &serde_json::json!({"modules": 4})).unwrap();
    assert_eq!(read_series(&path).unwrap(), cut);
}
