//! Generates the C header from the ABI's source (cbindgen) into OUT_DIR;
//! `NNADAPT_WRITE_HEADER=1` also writes it to include/nnadapt.h, the
//! committed copy that `tests/header.rs` compares against.

fn main() {
    let crate_dir = std::env::var("CARGO_MANIFEST_DIR").unwrap();
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("nnadapt.h");
    println!("cargo:rerun-if-changed=src/lib.rs");
    println!("cargo:rerun-if-changed=cbindgen.toml");
    println!("cargo:rerun-if-env-changed=NNADAPT_WRITE_HEADER");
    let config = cbindgen::Config::from_file(format!("{crate_dir}/cbindgen.toml")).expect("cbindgen.toml");
    let bindings = cbindgen::Builder::new().with_crate(&crate_dir).with_config(config).generate().expect("cbindgen could not read src/lib.rs");
    bindings.write_to_file(&out);
    if std::env::var_os("NNADAPT_WRITE_HEADER").is_some() {
        bindings.write_to_file(format!("{crate_dir}/../../include/nnadapt.h"));
    }
}
