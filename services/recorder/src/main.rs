//! The recorder process (`soccer run --record FILE.mcap`).

#[global_allocator]
static ALLOC: runtime::alloc::CountingAlloc = runtime::alloc::CountingAlloc;

fn main() {
    runtime::service::main_with_args(
        "recorder",
        env!("CARGO_PKG_DESCRIPTION"),
        recorder::service::run,
    )
}
