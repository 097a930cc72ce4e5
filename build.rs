//! Compiles the vendored DAQP (`vendor/daqp/`, the QP solver behind `milp::daqp`) and makes
//! binaries, tests and examples find a prebuilt, shared HiGHS at run time.
//!
//! DAQP is compiled with the flags of its own Python sdist (`setup.py` of daqp 0.11.0):
//! `-O3`, the reassociation it is tuned with, and `PROFILING`, which gives its solve and
//! setup times and its wall-clock `time_limit` (without it DAQP ignores the limit). The
//! same flags as the PyPI build, so that the two are measured on one code
//! (`docs/benchmarks.md`, "Sixth slice").
//!
//! When `highs-sys` discovers HiGHS through pkg-config (the prebuilt library that
//! `scripts/ensure-deps.sh` installs in `.deps/`), it links `libhighs.so` but sets no run-time
//! search path. This script adds the library's directory as an rpath, so `target/*/stlc` runs
//! without `LD_LIBRARY_PATH`, and a second one relative to the binary for `make install`. When HiGHS is compiled from source it is linked statically, and
//! pkg-config finds nothing here: nothing is added.

/// DAQP's C files, all of its library (`setup.py` lists the same eleven).
const DAQP_SOURCES: [&str; 11] = [
    "api.c",
    "auxiliary.c",
    "avi.c",
    "bnb.c",
    "daqp.c",
    "daqp_prox.c",
    "eq_elim.c",
    "factorization.c",
    "hierarchical.c",
    "presolve.c",
    "utils.c",
];

fn main() {
    println!("cargo:rerun-if-env-changed=PKG_CONFIG_PATH");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=vendor/daqp");
    println!("cargo:rerun-if-changed=src/milp/daqp/workspace.c");
    compile_daqp();
    if let Ok(libdir) = pkg_config::get_variable("highs", "libdir")
        && !libdir.is_empty()
    {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{libdir}");
        // After the checkout's copy, the one `make install` puts beside the installed binary
        // (`PREFIX/bin/stlc` finds `PREFIX/lib/stlc/libhighs.so`), so that an installed `stlc`
        // survives deleting or moving the clone.
        println!("cargo:rustc-link-arg=-Wl,-rpath,$ORIGIN/../lib/stlc");
    }
}

/// Compiles and links `vendor/daqp` as a static library.
fn compile_daqp() {
    let mut build = cc::Build::new();
    build
        .include("vendor/daqp/include")
        .files(DAQP_SOURCES.iter().map(|f| format!("vendor/daqp/src/{f}")))
        // stlc's own: DAQP's workspace kept across solves (`milp::daqp::DaqpWorkspace`).
        .file("src/milp/daqp/workspace.c")
        .define("PROFILING", None)
        // The optimisation of every profile: a debug build's tests solve with it too, and an
        // unoptimised DAQP would be measured against an optimised stlc.
        .opt_level(3)
        .flag_if_supported("-fassociative-math")
        .flag_if_supported("-fno-signed-zeros")
        .flag_if_supported("-fno-trapping-math")
        // Upstream's code, unmodified: its warnings are not ours to fix.
        .warnings(false);
    build.compile("daqp");
    // `sqrt`, `fabs` and friends (DAQP includes <math.h>); `clock_gettime` is in libc.
    if std::env::var("CARGO_CFG_TARGET_FAMILY").as_deref() == Ok("unix") {
        println!("cargo:rustc-link-lib=m");
    }
}
