# The rules the protos of `tpmddn.v1` keep (`buf lint`, buf 1.75 from npm: `@bufbuild/buf`),
# and what counts as a breaking change (`buf breaking` against `tpmddn-v1.binpb`, the image of
# the last release). .ci/run runs both; docs/api.md states the compatibility promise.
version: v2
modules:
  - path: .
lint:
  use:
    - STANDARD
  except:
    # Service names are the wire paths (`/tpmddn.v1.Simulator/Step`), named in every client,
    # health check and probe (docker-compose.yml, deploy/): renaming them breaks each one, and
    # the package already says what they are.
    - SERVICE_SUFFIX
    # Resource-style methods, as Google's API design guide has them (AIP-131, 133, 136): Get,
    # Create, Submit and Cancel return the resource itself (`Run`, `Submission`, `Evaluation`,
    # `SessionInfo`, `Frame`, ...), so one message answers several RPCs and a response is named
    # for what it is, not for the RPC. The same rule also lets three older names stand that are
    # not resources (`StatusResponse` of UpdateStatus, `ResetMapResponse` of Reset, `ArenaMessage`,
    # the server's side of the Play stream): renaming a message breaks generated client code.
    - RPC_REQUEST_RESPONSE_UNIQUE
    - RPC_RESPONSE_STANDARD_NAME
  # Each remaining exception is a `buf:lint:ignore` comment at its RPC, with its reason.
  disallow_comment_ignores: false
breaking:
  use:
    # Wire and generated-code compatibility: no field renumbered, retyped or removed, no RPC or
    # message removed or renamed, within `tpmddn.v1`.
    - FILE
