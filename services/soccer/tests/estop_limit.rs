//! The emergency-stop service takes `control.estop_senders` senders at once (each `soccer
//! estop` and each `soccer top` that pressed `e` holds one); one more is refused with an error
//! that names the limit and the key that sets it.

use std::path::Path;

use runtime::config::StackConfig;
use runtime::ipc::Ipc;
use soccer::estop::{EStopSender, SenderError};

#[test]
fn one_sender_past_the_limit_is_refused_naming_the_limit() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/stack.toml");
    let mut config = StackConfig::load(&file).unwrap();
    config.stack.prefix = format!("estoplim{}", std::process::id());
    config.control.estop_senders = 3;
    runtime::ipc::remove_stack_resources(&config.stack.prefix);
    {
        // Each sender its own process in real life; here each its own node.
        let nodes: Vec<Ipc> = (0..4)
            .map(|i| Ipc::new(&config.stack.prefix, &format!("sender-{i}")).unwrap())
            .collect();
        let senders: Vec<EStopSender> = nodes[..3]
            .iter()
            .map(|n| EStopSender::new(n, &config).unwrap())
            .collect();
        let err = match EStopSender::new(&nodes[3], &config) {
            Err(e) => e,
            Ok(_) => panic!("a fourth sender was accepted"),
        };
        assert!(matches!(err, SenderError::TooMany { limit: 3 }), "{err:?}");
        let msg = err.to_string();
        assert!(
            msg.contains("allows 3 senders") && msg.contains("control.estop_senders"),
            "{msg}"
        );
        // One gone, one more fits.
        drop(senders);
        EStopSender::new(&nodes[3], &config).unwrap();
    }
    runtime::ipc::remove_stack_resources(&config.stack.prefix);
}
