# Object nouns: synonyms (R0, teacher) and common-sense descriptions (R2), each split into the
# teacher's train / eval partitions. Every synonym and description maps back to its noun when
# parsed, so a rewrite can be checked to still name the same object. Plural: an `s` appended.
cube:
  synonyms: {train: [block], eval: [brick]}
  descriptions:
    train: [small square building block]
    eval: [six-sided toy block with equal edges]
can:
  synonyms: {train: [tin], eval: [canister]}
  descriptions:
    train: [small cylindrical container that holds soup]
    eval: [round metal container with flat ends]
plate:
  synonyms: {train: [dish], eval: [platter]}
  descriptions:
    train: [flat round dish you serve food on]
    eval: [shallow disc people eat dinner from]
bowl:
  synonyms: {train: [basin], eval: [dish bowl]}
  descriptions:
    train: [round deep dish for soup or cereal]
    eval: [hollow round vessel you eat porridge from]
basket:
  synonyms: {train: [bin], eval: [hamper]}
  descriptions:
    train: [open woven container for carrying groceries]
    eval: [box with low walls used to collect items]
button:
  synonyms: {train: [switch], eval: [push button]}
  descriptions:
    train: [round control you push to turn something on]
    eval: [small red knob that clicks when pushed down]
zone:
  synonyms: {train: [area], eval: [region]}
  descriptions:
    train: [marked patch on the table]
    eval: [painted circle on the tabletop]
# Landmarks, not objects: synonyms only, so R2 leaves them as they are.
table:
  synonyms: {train: [tabletop], eval: [work surface]}
robot:
  synonyms: {train: [robot arm], eval: [manipulator]}
# LIBERO's objects, so that real third-party instructions parse and rewrite too.
ramekin:
  synonyms: {train: [small dish], eval: [souffle cup]}
  descriptions: {train: [tiny baking dish for a single portion], eval: [little oven cup for creme brulee]}
cookies box:
  synonyms: {train: [cookie box], eval: [biscuit box]}
  descriptions: {train: [cardboard box of sweet baked snacks], eval: [carton that holds biscuits]}
cabinet:
  synonyms: {train: [cupboard], eval: [storage cabinet]}
  descriptions: {train: [standing storage furniture with drawers], eval: [wooden unit where things are stored]}
drawer:
  synonyms: {train: [sliding drawer], eval: [pull-out drawer]}
  descriptions: {train: [sliding storage box of the cabinet], eval: [compartment that pulls out of the cabinet]}
stove:
  synonyms: {train: [cooktop], eval: [burner]}
  descriptions: {train: [appliance that heats pots for cooking], eval: [hot plate used to cook food]}
wine bottle:
  synonyms: {train: [bottle of wine], eval: [wine flask]}
  descriptions: {train: [sealed container for pouring grape-based drinks], eval: [glass vessel of red wine]}
rack:
  synonyms: {train: [wine rack], eval: [holder]}
  descriptions: {train: [frame that holds bottles], eval: [stand with slots for bottles]}
cream cheese:
  synonyms: {train: [cream cheese pack], eval: [cheese spread]}
  descriptions: {train: [soft spreadable dairy block], eval: [tub of spread for bagels]}
cream cheese box:
  synonyms: {train: [box of cream cheese], eval: [cheese spread box]}
  descriptions: {train: [carton of soft spreadable cheese], eval: [package of bagel spread]}
alphabet soup:
  synonyms: {train: [can of alphabet soup], eval: [letter soup]}
  descriptions: {train: [canned soup with letter-shaped pasta], eval: [tin of soup full of little letters]}
bbq sauce:
  synonyms: {train: [barbecue sauce], eval: [grill sauce]}
  descriptions: {train: [smoky sauce for grilled meat], eval: [bottle of sauce for a cookout]}
butter:
  synonyms: {train: [stick of butter], eval: [butter pack]}
  descriptions: {train: [yellow dairy fat you spread on toast], eval: [block of churned cream]}
chocolate pudding:
  synonyms: {train: [pudding cup], eval: [cocoa pudding]}
  descriptions: {train: [sweet brown dessert cup], eval: [creamy chocolate snack]}
ketchup:
  synonyms: {train: [tomato ketchup], eval: [catsup]}
  descriptions: {train: [red sauce bottle for fries], eval: [squeezable tomato condiment]}
milk:
  synonyms: {train: [milk carton], eval: [carton of milk]}
  descriptions: {train: [white drink from cows], eval: [dairy drink in a carton]}
orange juice:
  synonyms: {train: [juice carton], eval: [carton of orange juice]}
  descriptions: {train: [citrus breakfast drink], eval: [drink squeezed from oranges]}
salad dressing:
  synonyms: {train: [dressing bottle], eval: [vinaigrette]}
  descriptions: {train: [sauce you pour over lettuce], eval: [bottle of vinaigrette for greens]}
tomato sauce:
  synonyms: {train: [can of tomato sauce], eval: [marinara]}
  descriptions: {train: [red sauce for pasta], eval: [jar of crushed tomatoes]}
moka pot:
  synonyms: {train: [espresso maker], eval: [stovetop coffee pot]}
  descriptions: {train: [metal pot that brews coffee on the stove], eval: [italian stovetop espresso brewer]}
mug:
  synonyms: {train: [cup], eval: [coffee mug]}
  descriptions: {train: [cup with a handle for hot drinks], eval: [ceramic vessel for tea]}
microwave:
  synonyms: {train: [microwave oven], eval: [micro oven]}
  descriptions: {train: [appliance that heats food with waves], eval: [box that warms leftovers]}
book:
  synonyms: {train: [hardcover], eval: [volume]}
  descriptions: {train: [bound stack of printed pages], eval: [thing you read stories in]}
caddy:
  synonyms: {train: [organizer], eval: [desk caddy]}
  descriptions: {train: [tray with compartments for small items], eval: [holder with sections]}
