//! `terrane`: the command-line tool over the Terrane library: the viewers (the default
//! with no subcommand), benchmarks, pictures, terrain generation and import, tile maps.
//! It only parses arguments and calls the library; each command lives in its module.

mod args;
mod bench;
mod pictures;
#[cfg(feature = "gpu")]
mod render;
mod terrain;
mod tiles;

use args::*;
use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    // Rust ignores SIGPIPE, so printing to a closed pipe (`terrane … | head -1`) would
    // panic; take the default action instead and end quietly, as other tools do.
    #[cfg(unix)]
    // SAFETY: called first thing in main, before any thread exists; SIG_DFL is a valid
    // disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    progress_bars();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("terrane: error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// On a terminal, the library's progress reports (writing, converting and reading
/// large GeoTIFFs, quadtree builds) as progress bars on stderr; nothing otherwise.
fn progress_bars() {
    use indicatif::{ProgressBar, ProgressStyle};
    use std::collections::HashMap;
    use std::io::IsTerminal;
    use std::sync::{Arc, Mutex};
    if !std::io::stderr().is_terminal() {
        return;
    }
    let bars: Mutex<HashMap<String, ProgressBar>> = Mutex::new(HashMap::new());
    let style = ProgressStyle::with_template("{msg} [{bar:40}] {percent}% ({elapsed}, {eta} left)")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    terrane::progress::set_sink(Some(Arc::new(move |r: &terrane::progress::Report| {
        let mut bars = bars.lock().unwrap_or_else(|e| e.into_inner());
        let bar = bars.entry(r.task.to_string()).or_insert_with(|| {
            let b = ProgressBar::new(r.total).with_style(style.clone());
            b.set_message(r.task.to_string());
            b
        });
        bar.set_position(r.done);
        if r.done >= r.total {
            bar.finish_and_clear();
            bars.remove(r.task);
        }
    })));
}

/// What every command returns; the error is printed as `terrane: error: …`.
pub type Res<T> = Result<T, Box<dyn std::error::Error>>;

fn run(cli: Cli) -> Res<()> {
    let Some(cmd) = cli.cmd else {
        #[cfg(feature = "viewer")]
        {
            // No subcommand: the viewer on the built-in terrain.
            use clap::Parser;
            let v = ViewerCli::parse_from(["terrane"]);
            return terrain::run_viewer(&v.args);
        }
        #[cfg(not(feature = "viewer"))]
        {
            use clap::CommandFactory;
            Cli::command().print_help()?;
            println!("\nBuilt without the `viewer` feature: try `terrane bench lod`.");
            return Ok(());
        }
    };
    match cmd {
        Cmd::Bench(BenchCmd::Lod(a)) => bench::bench_lod(&a),
        Cmd::Bench(BenchCmd::Edit(a)) => bench::bench_edit(&a),
        Cmd::Bench(BenchCmd::Sprites(a)) => bench::bench_sprites(&a),
        Cmd::Bench(BenchCmd::Pick(a)) => bench::bench_pick(&a),
        Cmd::Bench(BenchCmd::Props(a)) => bench::bench_props(&a),
        Cmd::Map(a) if matches!(a.what, MapWhat::Sprites) => pictures::map_sprites(&a),
        Cmd::Map(a) => pictures::map_lod(&a),
        #[cfg(feature = "gpu")]
        Cmd::Render(a) => render::run_render(&a),
        #[cfg(feature = "viewer")]
        Cmd::View(a) => terrain::run_viewer(&a),
        #[cfg(feature = "gpu")]
        Cmd::Bench(BenchCmd::Render(a)) => bench::bench_render(&a),
        Cmd::Bench(BenchCmd::Import(a)) => bench::bench_import(&a),
        Cmd::Import(a) => terrain::run_import(&a),
        Cmd::Bench(BenchCmd::Tiles(a)) => bench::bench_tiles(&a),
        Cmd::Bench(BenchCmd::Stream(a)) => bench::bench_stream(&a),
        Cmd::Tiles(TilesArgs { cmd: None, view }) => tiles::run_tiles_viewer(&view),
        Cmd::Tiles(TilesArgs {
            cmd: Some(TilesCmd::Demo { out }),
            ..
        }) => tiles::demo(&out),
        Cmd::Tiles(TilesArgs {
            cmd: Some(TilesCmd::Render(a)),
            ..
        }) => tiles::render(&a),
        Cmd::Generate(a) => terrain::generate(&a),
    }
}
