//! Builds (and with `--run`, runs) a scenario file with overrides: what the step check, the derived
//! defaults and the verdict say. `cargo run --release --example step_probe -p nnadapt-sim -- FILE [--run] [key=value...]`
fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let run = args.iter().any(|a| a == "--run");
    args.retain(|a| a != "--run");
    let text = std::fs::read_to_string(&args[0]).unwrap();
    let sc = nnadapt_sim::Scenario::from_toml(&text, &args[1..], "x").unwrap();
    match sc.build() {
        Ok(e) => {
            println!("ok dt = {} period = {}", e.sim.dt, e.sim.control_period);
            if run {
                match nnadapt_sim::run(&e, false) {
                    Ok(r) => println!("{}; rms last = {:?}; max|u| = {:?}", r.metrics.verdict, r.metrics.rms_e_last5, r.metrics.max_abs_u),
                    Err(e) => println!("failed: {e}"),
                }
            }
        }
        Err(e) => println!("refused: {e}"),
    }
}
