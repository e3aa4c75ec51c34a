use std::time::Instant;
use wsdensity::hermite::{Scale, Series, Sizes};
use wsdensity::manipulator::{Chain, Module, linspace};
fn main() {
    let legs = linspace(4, 0.15, 0.25);
    let module = Module::truss("vgt", 0.2, &legs, &legs, &legs, false).unwrap();
    let frames = Chain::repeat(module, 4).frames();
    let fr = &frames[..4_000_000];
    for sz in [Sizes::new(10, 10, 1), Sizes::new(1, 1, 10), Sizes::cube(10)] {
        let t = Instant::now();
        let s = Series::fit_frames(fr, sz, Scale::Fixed(0.25)).unwrap();
        println!("fit 4M {sz}: {:.3} s  mass {}", t.elapsed().as_secs_f64(), s.mass());
    }
}
