//! `cargo run --release -p urbanhuro-dsrqn --example bench_train [all|train|burn-adam|infer|burn] [seconds]`
//! (or `fingerprint STEPS`):
//! one part of `urbanhuro bench train` alone (for profiling).

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let part = args.get(1).map(String::as_str).unwrap_or("all");
    let secs: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(3.0);
    use urbanhuro_dsrqn::bench::*;
    match part {
        "train" => println!("train_steps_per_s {:.1}", bench_train_steps(secs)),
        "burn-adam" => println!(
            "burn_adam_train_steps_per_s {:.1}",
            bench_burn_adam_train_steps(secs)
        ),
        "infer" => println!("infer_states_per_s {:.0}", bench_infer(secs)),
        "fingerprint" => println!("fingerprint {:016x}", bench_train_fingerprint(secs as u64)),
        "burn" => println!("burn_infer_states_per_s {:.0}", bench_burn_infer(secs)),
        _ => println!("{:?}", bench_train(secs)),
    }
}
