"""One subpackage per method of the thesis. `TRAINERS` names, for each `fallsafe train`
method whose run is a `fallsafe.learn.run.TrainingRun`, its config class and its training
class, as import paths, so that a caller (the command line, `fallsafe.sweep`) reaches any
method without importing all of them."""

#: method name -> ("module:ConfigClass", "module:TrainingClass")
TRAINERS: dict[str, tuple[str, str]] = {
    "balance": (
        "fallsafe.methods.balance.config:BalanceConfig",
        "fallsafe.methods.balance.train:BalanceTraining",
    ),
    "falling": (
        "fallsafe.methods.falling.config:FallingConfig",
        "fallsafe.methods.falling.train:FallingTraining",
    ),
    "transfer": (
        "fallsafe.methods.transfer.config:TransferConfig",
        "fallsafe.methods.transfer.train:TransferTraining",
    ),
    "human-walk": (
        "fallsafe.methods.assist.config:WalkingConfig",
        "fallsafe.methods.assist.walking:WalkingTraining",
    ),
    "recovery": (
        "fallsafe.methods.assist.config:RecoveryConfig",
        "fallsafe.methods.assist.recovery:RecoveryTraining",
    ),
    "relay": (
        "fallsafe.methods.relay.config:RelayConfig",
        "fallsafe.methods.relay.train:RelayTraining",
    ),
}
