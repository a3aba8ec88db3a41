-- Method calls: objects are tables sharing a metatable; each call looks the method up.
local Account = {}
Account.__index = Account
function Account.new(rate)
  return setmetatable({balance = 0, rate = rate, moves = 0}, Account)
end
function Account:deposit(amount)
  self.balance = self.balance + amount
  self.moves = self.moves + 1
end
function Account:interest()
  return self.balance * self.rate
end
local a, b = Account.new(0.5), Account.new(0.25)
local earned = 0
for i = 1, 1500000 do
  a:deposit(i % 10)
  b:deposit(1)
  earned = earned + a:interest() - b:interest()
end
print(a.balance, b.balance, a.moves + b.moves, string.format("%.17g", earned))
