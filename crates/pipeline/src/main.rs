//! `pipeline`: runs the stages (work in progress; see its issue).

fn main() {
    println!("pipeline: not implemented yet");
}
