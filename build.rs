//! Makes binaries, tests and examples find a prebuilt, shared HiGHS at run time.
//!
//! When `highs-sys` discovers HiGHS through pkg-config (the prebuilt library that
//! `scripts/ensure-deps.sh` installs in `.deps/`), it links `libhighs.so` but sets no run-time
//! search path. This script adds the library's directory as an rpath, so `target/*/stlc` runs
//! without `LD_LIBRARY_PATH`, and a second one relative to the binary for `make install`. When HiGHS is compiled from source it is linked statically, and
//! pkg-config finds nothing here: nothing is added.

fn main() {
    println!("cargo:rerun-if-env-changed=PKG_CONFIG_PATH");
    println!("cargo:rerun-if-changed=build.rs");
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
