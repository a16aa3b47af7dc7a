fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let text = std::fs::read_to_string(&args[0]).unwrap();
    let sc = nnadapt_sim::Scenario::from_toml(&text, &args[1..], "x").unwrap();
    match sc.build() {
        Ok(e) => println!("ok dt = {} period = {}", e.sim.dt, e.sim.control_period),
        Err(e) => println!("refused: {e}"),
    }
}
