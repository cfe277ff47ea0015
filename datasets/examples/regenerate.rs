//! Rewrite the sample recordings in datasets/samples/ (after a deliberate change to the
//! simulator; the datasets tests compare the committed files with a fresh generation).

fn main() {
    let dir = datasets::samples::samples_dir();
    for p in datasets::samples::regenerate(&dir).expect("samples regenerate") {
        println!("{}", p.display());
    }
}
