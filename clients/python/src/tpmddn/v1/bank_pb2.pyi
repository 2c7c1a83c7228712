from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from typing import ClassVar as _ClassVar, Optional as _Optional

DESCRIPTOR: _descriptor.FileDescriptor

class GetBankIdentityRequest(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class GetBankIdentityResponse(_message.Message):
    __slots__ = ("bank_id", "dialect")
    BANK_ID_FIELD_NUMBER: _ClassVar[int]
    DIALECT_FIELD_NUMBER: _ClassVar[int]
    bank_id: str
    dialect: str
    def __init__(self, bank_id: _Optional[str] = ..., dialect: _Optional[str] = ...) -> None: ...
