//! The `archmesh` binary: parse flags, run, and turn errors into exit codes
//! in one place.
// Denied, not forbidden: `one_malloc_arena` and `trim_heap` hold the
// project's two unsafe calls (the library crates forbid it).
#![deny(unsafe_code)]

mod cli;

use cli::{Cli, Command};
use std::io::{IsTerminal, Write};
use std::process::ExitCode;

/// A flag error in one line, like every other error: clap's message, with
/// what it lists on the lines below it (the arguments missing, a tip), but
/// not its usage hint.
fn one_line(clap_error: &str) -> String {
    let parts: Vec<&str> = clap_error
        .lines()
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    let mut line = parts.first().copied().unwrap_or_default().to_string();
    for part in parts.iter().skip(1) {
        let joint = if part.starts_with("tip:") {
            "; "
        } else if line.ends_with(':') || part.starts_with('[') {
            " "
        } else {
            ", "
        };
        line.push_str(joint);
        line.push_str(part);
    }
    line
}

fn main() -> ExitCode {
    one_malloc_arena();
    remove_temporary_files_on_interrupt();
    let cli = match Cli::parse_checked() {
        Ok(cli) => cli,
        Err(e) if e.kind() == clap::error::ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            eprintln!(
                "archmesh: error: give a command: mesh or yplus (archmesh --help tells more)"
            );
            return ExitCode::from(1);
        }
        Err(e) if !e.use_stderr() => e.exit(),
        Err(e) => {
            eprintln!("archmesh: {}", one_line(&e.to_string()));
            return ExitCode::from(1);
        }
    };
    // With RUST_BACKTRACE set, the default hook prints the panic and its
    // backtrace too.
    let default_hook = std::env::var_os("RUST_BACKTRACE").map(|_| std::panic::take_hook());
    std::panic::set_hook(Box::new(move |info| {
        record_panic(info);
        if let Some(hook) = &default_hook {
            hook(info);
        }
    }));
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run(cli))) {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(e)) => {
            eprintln!("archmesh: error: {e}");
            // A mesh refused by its own quality gate is not bad input: its
            // own code, so that pipelines can tell the two apart.
            match e {
                archmesh::ArchmeshError::SolverChecks(_) => ExitCode::from(3),
                _ => ExitCode::from(1),
            }
        }
        // A panic is a bug, never the input's fault, but the user still
        // gets one line and no partial output: unwinding drops the staged
        // files (`output::Staged`) before anything was renamed.
        Err(_) => {
            let what = PANIC.get().map_or("unknown", String::as_str);
            eprintln!(
                "archmesh: internal error ({what}); nothing was written. This is a bug in archmesh: please report it with the input (RUST_BACKTRACE=1 shows where)"
            );
            ExitCode::from(70)
        }
    }
}

/// On Ctrl-C, SIGTERM or SIGHUP: the temporary files being written are
/// removed (a commit under way ends first) and the run exits as a shell
/// reports a SIGINT, 130, with one line. Without this a stopped run left
/// its `.NAME.PID.tmp` files behind.
fn remove_temporary_files_on_interrupt() {
    // No handler (another already set) leaves the default: the next run
    // into the directory sweeps what this one leaves.
    let _ = ctrlc::set_handler(|| {
        let found = archmesh::in_flight::abandon_all();
        let _ = writeln!(std::io::stderr(), "archmesh: {}", found.message());
        std::process::exit(130);
    });
}

/// The first panic's message and place, for the one-line report.
static PANIC: std::sync::OnceLock<String> = std::sync::OnceLock::new();

/// A panic hook that records instead of printing (a worker thread's panic
/// reaches `main` through rayon, which re-raises it there).
fn record_panic(info: &std::panic::PanicHookInfo<'_>) {
    let message = info
        .payload()
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| info.payload().downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "no message".into());
    let place = info
        .location()
        .map(|l| format!(" at {}:{}", l.file(), l.line()))
        .unwrap_or_default();
    let _ = PANIC.set(format!("{message}{place}"));
}

/// One malloc arena for every thread (glibc), unless the user chose the
/// arena count (`MALLOC_ARENA_MAX`, or `arena_max` in `GLIBC_TUNABLES`).
/// glibc gives each thread that allocates an arena of its own; memory freed
/// in a worker's arena mostly stays resident, and which worker allocates
/// and frees which list varies with the work stealing, so the peak varied
/// by a tenth from run to run. With one arena the peak resident memory
/// fell by 10–20 % on large runs (Reichstag at 0.035 m: 1012–1035 →
/// 814–850 MiB; skyline at 0.5 m: 281–298 → 253–260 MiB), and its spread
/// with it, at the same speed on two threads (measured; the hot loops do
/// not allocate, and each thread's cache of small blocks takes no lock).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[allow(unsafe_code)]
fn one_malloc_arena() {
    let tunes_arenas = std::env::var("GLIBC_TUNABLES").is_ok_and(|t| t.contains("arena_max"));
    if std::env::var_os("MALLOC_ARENA_MAX").is_none() && !tunes_arenas {
        // SAFETY: mallopt only sets an allocator parameter, and this runs
        // first in main, before any other thread exists (rayon's pool is
        // built later, and no dependency runs code before main). Its
        // result (0 if refused) needs no answer: the run is the same, with
        // more memory.
        unsafe {
            libc::mallopt(libc::M_ARENA_MAX, 1);
        }
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn one_malloc_arena() {}

/// The run's progress: the spinner, and the heap trimmed before the files.
struct Shown(archmesh::progress::Spinner);

impl archmesh::pipeline::Progress for Shown {
    fn stage(&mut self, name: &'static str) {
        self.0.stage(name);
    }

    fn release_freed_memory(&mut self) {
        trim_heap();
    }
}

/// Hands the heap's free pages back to the system (glibc's `malloc_trim`).
/// Before the mesh files are written, the stages' freed work memory (the
/// smoother's tables, the layers' maps, the extension's lists) stayed
/// resident, and the writers' face list and buffers came on top of it: the
/// peak resident memory fell by 10–12 % on mid sizes (the Reichstag at
/// 0.1 m: 136–146 → 122–125 MiB, 7 runs each; the skyline at 0.5 m
/// 227–233 → 215–220 MiB, 5 runs), with the write stage's time unchanged
/// (151–175 → 159–178 ms and 251–256 → 245–259 ms). A trim before the
/// preview as well (measured while the preview still drew a whole canvas)
/// saved nothing more at 0.1 m and slowed the preview by two thirds
/// (44 → 75 ms: its canvas faulted the trimmed pages back in); before
/// every stage, it cost a tenth of the run.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[allow(unsafe_code)]
fn trim_heap() {
    // SAFETY: malloc_trim only returns free memory to the system; it is
    // thread-safe (it takes each arena's lock in turn) and touches no live
    // block.
    // Its result (whether memory was released) needs no answer.
    unsafe {
        libc::malloc_trim(0);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn trim_heap() {}

fn run(cli: Cli) -> Result<(), archmesh::ArchmeshError> {
    match cli.command {
        Command::Mesh(args) => {
            let settings = args.into_settings()?;
            let show = !cli.quiet && std::io::stderr().is_terminal();
            let mut progress = Shown(archmesh::progress::Spinner::new(show));
            let outcome = on_worker(|| archmesh::run::run_mesh(&settings, &mut progress))?;
            progress.0.finish();
            if !cli.quiet {
                print_summary(&outcome, cli.verbose);
            }
            Ok(())
        }
        Command::Yplus(args) => {
            let json = args.json;
            let input = args.into_input()?;
            let r = archmesh::yplus::size_first_cell(&input).map_err(|e| {
                archmesh::ArchmeshError::Option {
                    key: "yplus".into(),
                    why: e.to_string(),
                }
            })?;
            let text = if json {
                serde_json::to_string_pretty(&r)
                    .map_err(|e| archmesh::ArchmeshError::Model(e.to_string()))?
                    + "\n"
            } else {
                archmesh::yplus::describe(&r)
            };
            // The result is the output: failing to print it is the error
            // (println! would panic).
            let mut stdout = std::io::stdout().lock();
            stdout
                .write_all(text.as_bytes())
                .and_then(|()| stdout.flush())
                .map_err(|e| {
                    archmesh::ArchmeshError::Model(format!(
                        "cannot write the result to standard output ({e})"
                    ))
                })
        }
    }
}

/// Runs `job` on a worker of a rayon pool sized as the global one would be
/// (`RAYON_NUM_THREADS`, else the cores). A parallel loop started from
/// outside the pool hands its work to a worker and sleeps until it is done,
/// a futex wake-up per loop; the smoother starts one per colour class and
/// sweep. Started on a worker, the loop runs in place.
fn on_worker<T: Send>(job: impl FnOnce() -> T + Send) -> T {
    match rayon::ThreadPoolBuilder::new().build() {
        Ok(pool) => pool.install(job),
        Err(_) => job(),
    }
}

/// `println!` that does not panic when standard output is closed or full:
/// the summary is for a person, and the files are written by then.
macro_rules! say {
    ($($t:tt)*) => {{
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

fn print_summary(o: &archmesh::run::RunOutcome, verbose: bool) {
    let r = &o.report;
    let q = &r.quality.paper;
    say!(
        "{} quads, {} points; scaled Jacobian min {:.3}, skew angle {:.1}–{:.1}°",
        r.cells,
        r.points,
        q.scaled_jacobian.min,
        q.skew_angle.min,
        q.skew_angle.max
    );
    if let Some(c) = &r.solver_checks {
        let (foam, fluent) = (&c.openfoam, &c.fluent);
        say!(
            "checkMesh will see non-orthogonality max {:.1}° (average {:.1}°), skewness max {:.2}, aspect ratio max {:.0}; Fluent orthogonal quality min {:.3}",
            foam.non_orthogonality_max_deg,
            foam.non_orthogonality_avg_deg,
            foam.skewness_max,
            foam.aspect_ratio_max,
            fluent.orthogonal_quality_min
        );
    }
    for w in r.warnings.iter().take(if verbose { usize::MAX } else { 5 }) {
        say!("warning: {w}");
    }
    if verbose {
        for w in &r.worst_cells {
            say!(
                "worst cell {}: scaled Jacobian {:.3} at ({:.3}, {:.3}) m",
                w.cell,
                w.scaled_jacobian,
                w.x,
                w.y
            );
        }
    }
    for f in &o.files {
        if verbose
            || !f
                .components()
                .any(|c| c.as_os_str() == "polyMesh" || c.as_os_str() == "system")
        {
            say!("wrote {}", f.display());
        }
    }
}
