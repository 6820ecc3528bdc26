//! One robot's SRP transmitter process.

#[global_allocator]
static ALLOC: runtime::alloc::CountingAlloc = runtime::alloc::CountingAlloc;

fn main() {
    runtime::service::main(
        "srp-tx",
        env!("CARGO_PKG_DESCRIPTION"),
        srp_tx::service::run,
    )
}
