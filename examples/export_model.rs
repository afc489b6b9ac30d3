//! Writes the assembled model of an embedded run config as JSON for the
//! dense NumPy prototype (`benches/python/prototype.py`; layout in
//! `benches/support/model_json.rs`):
//!
//!     cargo run --release --example export_model -- OUT_DIR [CONFIG]
//!
//! CONFIG defaults to `paper_case1_loose.toml`; the file is
//! `OUT_DIR/model.json`.

#[path = "../benches/support/model_json.rs"]
mod model_json;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(dir) = args.first() else {
        eprintln!("usage: export_model OUT_DIR [CONFIG (default paper_case1_loose.toml)]");
        std::process::exit(2);
    };
    let name = args
        .get(1)
        .map(String::as_str)
        .unwrap_or("paper_case1_loose.toml");
    let dir = std::path::Path::new(dir);
    if let Err(e) = std::fs::create_dir_all(dir) {
        eprintln!("{}: {e}", dir.display());
        std::process::exit(1);
    }
    let path = dir.join("model.json");
    match model_json::write_model_json(name, &path) {
        Ok(()) => println!("wrote {} ({name})", path.display()),
        Err(e) => {
            eprintln!("export_model: {e}");
            std::process::exit(1);
        }
    }
}
