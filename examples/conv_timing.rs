use std::time::Instant;
use wsdensity::hermite::{ConvolutionPlan, Series, Sizes};
fn main() {
    let n: usize = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(40);
    let mut f = Series::zeros(Sizes::cube(n), 0.25);
    let mut st = 1u64;
    for v in f.a_mut().iter_mut() {
        st = st.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        *v = (st >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
    }
    let t = Instant::now();
    let plan = ConvolutionPlan::new(f.sizes(), f.sizes(), 1.0);
    println!("plan {:.3}", t.elapsed().as_secs_f64());
    for _ in 0..3 {
        let t = Instant::now();
        let r = plan.execute(&f, &f);
        println!("conv {:.4} {}", t.elapsed().as_secs_f64(), r.log_factor());
    }
}
